"""Example machine descriptions shipped with the symbolic kit (its example scenarios name
them by module); docs/your-own-machine.md builds the same one-axis machine from an empty
file."""
