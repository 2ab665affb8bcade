"""helisim: a real-time helicopter flight simulator with a reduced-order rotor model in the loop."""

__version__ = "0.1.0"


def code_version() -> str:
    """``helisim <version> (<git commit>)``, the commit left out where this is not a git checkout (what
    provenance records say built a file)."""
    import subprocess
    from pathlib import Path

    try:
        rev = subprocess.run(
            ["git", "-C", str(Path(__file__).resolve().parent.parent), "rev-parse", "--short=12", "HEAD"],
            capture_output=True, text=True, timeout=5,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        rev = ""
    return f"helisim {__version__}" + (f" ({rev})" if rev else "")
