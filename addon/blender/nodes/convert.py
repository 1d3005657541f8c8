"""A bivar node tree to and from `bivar-tf/1` (the command line's format).

Blender keeps float properties in 32 bits. Export writes each value as the
shortest decimal that reads back as the same float32 (``0.55``, not
``0.550000011920929``), so

- tree -> JSON -> tree gives back every property bit for bit;
- JSON -> tree -> JSON gives back the document exactly (as
  `bivar.core.transfer` writes it) when its numbers have at most about 7
  significant digits, which hand-written transfer functions have; other
  values come back rounded to float32.

Widgets are the widget nodes linked into the output node's Widgets socket,
in the order the links were made (`multi_input_sort_id`; muted nodes are left out); the 1D node is the one linked
into its 1D socket.
"""
import numpy as np

WIDGET_NODES = {"box": "BivarBoxNode", "gaussian": "BivarGaussianNode",
                "triangle_bands": "BivarTriangleBandsNode", "sine_bands": "BivarSineBandsNode",
                "trapezoid": "BivarTrapezoidNode", "tent": "BivarTentNode", "ramp": "BivarRampNode"}


def f32(value) -> float:
    """The shortest decimal of a float32 value, as a Python float.

    `str`, not `repr`: numpy 2's repr of a scalar is ``np.float32(0.55)``.
    """
    return float(str(np.float32(value)))


def f32s(values) -> list:
    return [f32(v) for v in values]


def output_node(tree):
    """The tree's output node (the active one if there are several), or None."""
    outputs = [n for n in tree.nodes if n.bl_idname == "BivarOutputNode"]
    if not outputs:
        return None
    active = tree.nodes.active
    return active if active in outputs else outputs[0]


def _source(link):
    """The node feeding a link, through reroutes; None when the chain is broken or muted."""
    node = link.from_node
    while node is not None and node.bl_idname == "NodeReroute":
        links = node.inputs[0].links
        node = links[0].from_node if links else None
    if node is None or node.mute or not link.is_valid or link.is_muted:
        return None
    return node


def linked_widgets(tree) -> list:
    """Widget nodes feeding the output, in the order their links are listed."""
    out = output_node(tree)
    if out is None:
        return []
    links = sorted(out.inputs["Widgets"].links, key=lambda link: link.multi_input_sort_id)
    nodes = [_source(link) for link in links]
    return [n for n in nodes if n is not None and hasattr(n, "widget_dict")]


def tree_to_dict(tree) -> dict:
    """The tree as a validated `bivar-tf/1` document (the core's canonical form).

    Raises
    ------
    TransferFunctionError
        No output node, or a widget the core rejects (its message names the widget).
    """
    from ...core.errors import TransferFunctionError
    from ...core.transfer import FORMAT, parse_transfer_function
    out = output_node(tree)
    if out is None:
        raise TransferFunctionError(f"node tree {tree.name!r} has no Transfer Function Output node")
    doc = {"format": FORMAT, **out.settings_dict(), "widgets": [_widget(node) for node in linked_widgets(tree)]}
    links = out.inputs["1D"].links
    node1d = _source(links[0]) if links else None
    if node1d is not None and hasattr(node1d, "transfer1d_dict"):
        doc["transfer1d"] = node1d.transfer1d_dict()
    return parse_transfer_function(doc).to_dict()


def _widget(node) -> dict:
    """A widget node's `bivar-tf/1` dict, with its colour ramp if it has one."""
    out = node.widget_dict()
    ramp = node.color_ramp_dict()
    if ramp is not None:
        out["color_ramp"] = ramp
    return out


def tree_to_tf(tree):
    """The tree as a `bivar.core.transfer.TransferFunction`."""
    from ...core.transfer import parse_transfer_function
    return parse_transfer_function(tree_to_dict(tree))


def dict_to_tree(data: dict, tree) -> None:
    """Replace the nodes of `tree` by the transfer function `data` (validated first).

    Raises
    ------
    TransferFunctionError
        When `data` is not a valid `bivar-tf/1` document; `tree` is then left as it was.
    """
    from ...core.transfer import parse_transfer_function
    canonical = parse_transfer_function(data).to_dict()
    tree.nodes.clear()
    out = tree.nodes.new("BivarOutputNode")
    out.location = (400.0, 0.0)
    out.set_from(canonical)
    for index, widget in enumerate(canonical["widgets"]):
        node = tree.nodes.new(WIDGET_NODES[widget["type"]])
        node.location = (0.0, 300.0 - 320.0 * index)
        node.set_from(widget)
        node.set_color_ramp(widget.get("color_ramp"))
        tree.links.new(node.outputs["Widget"], out.inputs["Widgets"])
    if "transfer1d" in canonical:
        node = tree.nodes.new("BivarTransfer1DNode")
        node.location = (0.0, 300.0 - 320.0 * len(canonical["widgets"]))
        node.set_from(canonical["transfer1d"])
        tree.links.new(node.outputs["1D"], out.inputs["1D"])
    tree.nodes.active = out
