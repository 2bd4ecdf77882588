"""The bundled configuration files, installed as the package ``mavaug.configs`` (pyproject.toml)."""
