"""What a run is asked to do: the settings schema, the scenario, encounter and profile files,
command-line overrides, and the mapping from the paper's units onto aircraft."""
