"""Offline tools: database build and validation, benchmarks, figures."""
