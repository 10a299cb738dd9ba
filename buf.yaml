# buf lint / breaking for protos/ (no remote deps, no plugins).
version: v2
modules:
  - path: protos
lint:
  use:
    - STANDARD
breaking:
  use:
    - FILE
