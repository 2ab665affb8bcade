"""The sections of ``helisim report`` (``tools/report.py``): one module per topic, each registering its
sections with ``tools.report.section``. Every module here is imported by the report; add a module to add
a section (``tools/report.py`` says how)."""
