"""One module per mission: wires its plants and systems into a diagram, and turns its logs into metrics."""
