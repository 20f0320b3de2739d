"""Gaussian HMMs: the model files, Baum–Welch, windowed scoring, training, the selection grids (Tables 4, 8, 12), and the cross-validated variant's summary file."""
