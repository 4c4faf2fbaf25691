"""New aircraft profiles from any JSBSim model: trim scan, proposed envelope, designed and checked gains."""
