"""What the harness writes: files committed whole, terminal tables, safe text."""
