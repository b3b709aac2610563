# Certify committed oatrace recordings on every push: a GitHub Actions workflow.
#
# Copy to .github/workflows/oatrace.yml in a repository that keeps its runs in
# recordings/ (one .mcap per run) with their expected verdicts in
# recordings/expected.json. It installs the core profile only — numpy, scipy, pandas,
# mcap, protobuf, typer, rich: no solver, no viewer — because checking a recording
# recomputes every certificate from the recorded numbers and never re-runs a controller.
# See examples/ci/README.md.
name: oatrace certificates

on:
  push:
  pull_request:

jobs:
  check:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
        with:
          lfs: true  # if the recordings are stored with Git LFS
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
          cache: pip
      # Core install only. In the oatrace repository itself use `pip install .`;
      # elsewhere `pip install oatrace` (pin it, e.g. oatrace==0.1.0, for stable verdicts).
      - name: Install oatrace (core)
        run: pip install oatrace
      # Exit 0: every verdict matches expected.json; 1: a mismatch (a certificate
      # violated or inconclusive that was expected to hold, or the reverse);
      # 2: a recording is unreadable, truncated or corrupt.
      - name: Check the recordings against their expected verdicts
        run: oatrace check recordings/ --expect recordings/expected.json --junit oatrace-junit.xml
      - name: Upload the JUnit report
        if: always()  # also when the check failed: that is when you want to read it
        uses: actions/upload-artifact@v4
        with:
          name: oatrace-junit
          path: oatrace-junit.xml

  # Alternative: the certificates as pytest items (one per recording and certificate),
  # e.g. inside an existing pytest job. Needs pytest next to the core install.
  pytest:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
        with:
          lfs: true
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
          cache: pip
      - name: Install oatrace (core) and pytest
        run: pip install oatrace pytest
      # Without --oatrace-expect a violated or inconclusive certificate fails its item.
      - name: Certificates as tests
        run: pytest --oatrace recordings/ --oatrace-expect recordings/expected.json --junitxml oatrace-pytest.xml
      - name: Upload the pytest JUnit report
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: oatrace-pytest-junit
          path: oatrace-pytest.xml
