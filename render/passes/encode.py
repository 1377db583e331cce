"""Output encode: the linear beauty as 8-bit sRGB on the GPU (encode_srgb.frag), for PNG frames.
The readback is 4 bytes a pixel instead of 16 and the CPU does no transfer curve; EXR output
still reads the linear float beauty."""

from __future__ import annotations

from ..gpu import ScreenPass, Target


class EncodePass:
    def __init__(self, gl):
        self.screen = ScreenPass(gl, "encode_srgb.frag")

    def run(self, beauty, target: Target) -> Target:
        self.screen.draw(target, {"u_beauty": beauty}, {})
        return target


def srgb8_target(ctx, size) -> Target:
    return Target(ctx, size, {"srgb": "color8"}, depth=False)
