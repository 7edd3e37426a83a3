"""Training configs: installed as package data of ``agents.configs`` (see ``agents.assets``)."""
