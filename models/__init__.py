"""Reference RL networks built from torchsym (EquivariantQNetwork, EquivariantCritic, ...).

Reserved for the layer-library issue; importable as ``torchsym.models`` once it lands.
"""
