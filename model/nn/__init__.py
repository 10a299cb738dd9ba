"""Reusable, exportable building blocks: frames (`geometry`), embeddings and masked attention."""
