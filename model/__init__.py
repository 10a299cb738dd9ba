"""SRefiner training, evaluation and export. Importing `model` or `model.io_spec` never imports torch."""
