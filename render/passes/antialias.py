"""Pass 9: edge anti-aliasing of the composite (fxaa.frag, after FXAA 3.11 quality): silhouettes
and shadow edges get the partial coverage a supersampled render would give them, at the cost of
a few screen passes; the coverage alpha is filtered with the colour (the EXR's A). A mask program
marks the pixels whose contrast makes them an edge; the filter runs on those only and the rest are
copied (the early depth test skips each program's other pixels)."""

from __future__ import annotations

import moderngl

from ..gpu import ScreenPass, Target

MASK, FLAT, EDGE = -1, 0, 1  # fxaa.frag's FXAA_PASS values (its pixel classes)


def class_depth(pixel_class: int) -> float:
    """The depth the mask program writes for a pixel class (fxaa.frag's class_depth)."""
    return 0.25 * (pixel_class + 1)


class AntialiasPass:
    def __init__(self, gl):
        self.mask = ScreenPass(gl, "fxaa.frag", {"FXAA_PASS": str(MASK)})
        self.classes = {c: ScreenPass(gl, "fxaa.frag", {"FXAA_PASS": str(c)}) for c in (FLAT, EDGE)}

    def run(self, composite: moderngl.Texture, spec, target: Target) -> Target:
        """`composite`: the shaded frame (linear RGB, coverage alpha; bilinear filtering)."""
        uniforms = {
            "u_edge_threshold": spec.edge_threshold,
            "u_edge_threshold_min": spec.edge_threshold_min,
            "u_subpixel": spec.subpixel,
            "u_search_steps": spec.search_steps,
        }
        textures = {"u_image": composite}
        self.mask.draw_mask(target, textures, uniforms)
        for pixel_class, screen in self.classes.items():
            screen.draw_layer(target, class_depth(pixel_class), textures, uniforms)
        return target
