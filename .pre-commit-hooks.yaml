# pre-commit hooks provided by spikecert (https://pre-commit.com); usage in docs/ci.md.
# Design specs are named *.spikecert.toml (the same files the pytest plugin collects).
- id: spikecert-check
  name: spikecert check
  description: >-
    Certify the changed controller designs (*.spikecert.toml). Fails when a design is
    not certified or regressed against its baseline (exit 1), or does not load (exit 2).
  entry: spikecert check
  language: python
  files: \.spikecert\.toml$
  require_serial: true
