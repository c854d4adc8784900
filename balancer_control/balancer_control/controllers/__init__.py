"""Balance controllers; each module holds one family, all share :mod:`.base`'s interface."""
