"""Pre-training the kit's own heads on its own expert demonstrations (train split only).

- :mod:`.demos`: demonstration datasets (regenerable from seeds, cached as arrays)
- :mod:`.augment`: Transporter-style SE(2) augmentation of heightmaps and pixel labels
- :mod:`.cliport`: the CLIPort-style head's training loop, checkpoints and export
"""
