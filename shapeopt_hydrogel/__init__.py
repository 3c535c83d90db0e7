"""shapeopt_hydrogel: Flory-Rehner hydrogels under confinement, as a shapeopt plugin."""
