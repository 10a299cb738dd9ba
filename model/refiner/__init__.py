"""SRefiner network, soft-braid topology, loss, training loop and CLI (`srefiner train-refiner`)."""
