"""The composition root: the `hri` CLI, the viser scene, the HTTP API, the executor."""
