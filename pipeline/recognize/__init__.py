"""The recognizers (streaming and batch), their factory from model files and SwitchFunc's parameters, and the offline replay of frames through them."""
