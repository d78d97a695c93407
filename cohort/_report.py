"""Placeholder replaced below."""


def write_report(out, run=None):
    return {}
