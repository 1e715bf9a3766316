"""torchsym."""
