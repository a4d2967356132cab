"""Studies and doc generators: run from the repository root, python -m scripts.NAME."""
