"""Example plugins, each one file: ``docs/extending.md`` walks through them."""
