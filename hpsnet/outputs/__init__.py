"""Layer 5, outputs: plots, the HTML report and the FMU export.  Imports the layers below only."""
