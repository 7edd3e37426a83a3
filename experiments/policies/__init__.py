"""The shipped policies: installed as package data of ``agents.shipped`` (see ``agents.assets``)."""
