"""Inference without the training code: ``nvae export`` writes the encoder (posterior mean) as
ONNX or TorchScript plus the controller's settings as JSON; :mod:`.runtime` runs them."""
