"""Layer 4, analyses: modal, calibration, certified roots, time domain, linearisation, frequency
responses, studies, and the model-free numerics they use.  Imports the layers below only."""
