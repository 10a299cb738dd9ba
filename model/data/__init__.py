"""Scenes from raw recordings: schema, readers, cache, collate."""
