"""FMI 3.0 modelDescription.xml (placeholder until the FMI 3 wrapper lands)."""


def model_description(layout, guid, sources, timestamp=""):
    return ""


def build_description(name, sources):
    return ""
