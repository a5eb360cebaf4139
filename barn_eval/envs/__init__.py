"""Gymnasium environments: ``barn_eval/BarnNav-v0`` (barn_nav) and its vector form."""
