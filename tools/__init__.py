"""Command-line tools over both halves: the `srefiner` console script, the Python client commands, the load test,
the fuzzer and the benchmark. They import `model` and `service`; neither of those imports `tools`."""
