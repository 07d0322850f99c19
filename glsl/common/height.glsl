// Measurement-mode map reconstruction: bilinear over four texelFetch at mip 0.
//
// Twin of src/surface/sample.rs (sample_bilinear_f32, gradient_bilinear_f32):
// the same float operations in the same order, so CPU and GPU agree bit for
// bit. Every arithmetic result is `precise` so no compiler or driver fuses a
// multiply and an add into an fma the Rust side does not perform.
//
// Conventions: texel centres at (i + 0.5) / W; uv (0, 0) is the outer corner
// of the first texel of the first PNG row, v grows down the rows; no flips.
// Derivatives are per uv unit (one full-unit rise over one texel = W).
// Valid while |uv * textureSize| < 2^31 (float-to-int conversion limit).

#ifndef ASP_HEIGHT_GLSL
#define ASP_HEIGHT_GLSL

#include <common/cost.glsl>

#define ASP_ADDRESS_REPEAT 0
#define ASP_ADDRESS_CLAMP 1
#define ASP_ADDRESS_MIRROR_REPEAT 2

// i modulo n into 0..n-1 for any sign of i. GLSL leaves % undefined for
// negative operands, so only non-negative values are ever divided.
int asp_wrap(int i, int n) {
    int r = abs(i) % n;
    return (i < 0 && r != 0) ? n - r : r;
}

// A texel index i modulo the map's side n (n, or 2n for mirror-repeat). The
// renderer defines ASP_POW2_MAPS for a material whose every map the shaders
// address (height, normal, albedo, derived tables) is a power of two a side
// (render::plan, `pow2_maps`): the index then takes a mask, as two's
// complement makes i & (n - 1) the non-negative residue for either sign.
// llvmpipe scalarises the integer divide of % per SIMD lane, and a runtime
// test of n still runs both sides under its execution mask, so the choice
// is made at compile time. Other sizes take asp_wrap. tests/glsl_twins.rs
// runs both paths against the Rust twin in every address mode.
int asp_wrap_texels(int i, int n) {
#ifdef ASP_POW2_MAPS
    return i & (n - 1);
#else
    return asp_wrap(i, n);
#endif
}

// Integer texel index i brought into 0..n-1 by the address mode.
int asp_address(int i, int n, int mode) {
    if (mode == ASP_ADDRESS_CLAMP) {
        return clamp(i, 0, n - 1);
    }
    if (mode == ASP_ADDRESS_MIRROR_REPEAT) {
        int r = asp_wrap_texels(i, 2 * n);
        return r < n ? r : 2 * n - 1 - r;
    }
    return asp_wrap_texels(i, n);
}

// The four texels around uv and the fractions inside their cell.
struct AspBilinearCell {
    vec4 h00;
    vec4 h10;
    vec4 h01;
    vec4 h11;
    vec2 t;
    vec2 size;
};

AspBilinearCell asp_bilinear_cell(sampler2D tex, vec2 uv, int address_mode) {
    ivec2 n = textureSize(tex, 0);
    vec2 size = vec2(n);
    precise vec2 x = uv * size - 0.5;
    vec2 f = floor(x);
    ivec2 i0 = ivec2(f);
    precise vec2 t = x - f;
    int ia = asp_address(i0.x, n.x, address_mode);
    int ib = asp_address(i0.x + 1, n.x, address_mode);
    int ja = asp_address(i0.y, n.y, address_mode);
    int jb = asp_address(i0.y + 1, n.y, address_mode);
    AspBilinearCell c;
    c.h00 = texelFetch(tex, ivec2(ia, ja), 0);
    c.h10 = texelFetch(tex, ivec2(ib, ja), 0);
    c.h01 = texelFetch(tex, ivec2(ia, jb), 0);
    c.h11 = texelFetch(tex, ivec2(ib, jb), 0);
    ASP_COUNT_FETCH(4);
    c.t = t;
    c.size = size;
    return c;
}

// Bilinear reconstruction of every channel at uv.
vec4 asp_bilinear(sampler2D tex, vec2 uv, int address_mode) {
    AspBilinearCell c = asp_bilinear_cell(tex, uv, address_mode);
    precise vec2 s = 1.0 - c.t;
    precise vec4 top = c.h00 * s.x + c.h10 * c.t.x;
    precise vec4 bottom = c.h01 * s.x + c.h11 * c.t.x;
    precise vec4 r = top * s.y + bottom * c.t.y;
    return r;
}

// (dh/du, dh/dv) of a cell's red bilinear patch, per uv unit.
vec2 asp_cell_gradient(AspBilinearCell c) {
    precise vec2 s = 1.0 - c.t;
    precise float du = ((c.h10.r - c.h00.r) * s.y + (c.h11.r - c.h01.r) * c.t.y) * c.size.x;
    precise float dv = ((c.h01.r - c.h00.r) * s.x + (c.h11.r - c.h10.r) * c.t.x) * c.size.y;
    return vec2(du, dv);
}

// (dh/du, dh/dv) of the red channel's bilinear patch at uv, per uv unit.
// On a line through texel centres this is the +u / +v side's derivative.
vec2 asp_height_gradient(sampler2D tex, vec2 uv, int address_mode) {
    return asp_cell_gradient(asp_bilinear_cell(tex, uv, address_mode));
}

// The cell's red channel only (the other channels are not read): with
// ASP_HEIGHT_GATHER one textureGather instead of four texelFetch and their
// addressing. The renderer defines it for a shell-riding technique's
// fragment stage where the height map is a power of two a side, addressed
// `repeat`, in measurement sampling (render::plan, `height_gather`): its
// one sampler wraps by repeat, and the gather's texels are then those
// asp_address picks. The selection is the same arithmetic as
// asp_bilinear_cell's (x = uv * size - 0.5, floor, mask): the sampler
// computes it so on llvmpipe, and tests/glsl_twins.rs checks every
// queried uv, texel centres, cell edges and far tiles included, bit for
// bit against the texelFetch path. The weights are computed here as there,
// so the patch is the same bit for bit.
AspBilinearCell asp_red_cell(sampler2D tex, vec2 uv, int address_mode) {
#ifdef ASP_HEIGHT_GATHER
    ivec2 n = textureSize(tex, 0);
    vec2 size = vec2(n);
    precise vec2 x = uv * size - 0.5;
    vec2 f = floor(x);
    precise vec2 t = x - f;
    // Gather order: (i0, j1), (i1, j1), (i1, j0), (i0, j0).
    vec4 g = textureGather(tex, uv, 0);
    ASP_COUNT_GATHER(1);
    AspBilinearCell c;
    c.h00 = vec4(g.w, 0.0, 0.0, 0.0);
    c.h10 = vec4(g.z, 0.0, 0.0, 0.0);
    c.h01 = vec4(g.x, 0.0, 0.0, 0.0);
    c.h11 = vec4(g.y, 0.0, 0.0, 0.0);
    c.t = t;
    c.size = size;
    return c;
#else
    return asp_bilinear_cell(tex, uv, address_mode);
#endif
}

// The red channels of the 2x2 texels from column i, row j (wrapped by the
// sampler's repeat, the mask on a power-of-two map), by one textureGather
// at the quad's centre (i + 1, j + 1) / size: that coordinate is exact in
// f32 (size a power of two, |i|, |j| < 2^22), so the sampler's
// x = uv * size - 0.5 is i + 0.5 exactly and its floor is i, whatever
// rounding the sampler's own arithmetic has. Gather order: (i, j + 1),
// (i + 1, j + 1), (i + 1, j), (i, j).
vec4 asp_gather_quad(sampler2D tex, ivec2 ij, vec2 size) {
    ASP_COUNT_GATHER(1);
    return textureGather(tex, (vec2(ij) + 1.0) / size, 0);
}

// The red channel's bilinear at uv (asp_bilinear(...).r, by asp_red_cell).
float asp_bilinear_red(sampler2D tex, vec2 uv, int address_mode) {
    AspBilinearCell c = asp_red_cell(tex, uv, address_mode);
    precise vec2 s = 1.0 - c.t;
    precise float top = c.h00.r * s.x + c.h10.r * c.t.x;
    precise float bottom = c.h01.r * s.x + c.h11.r * c.t.x;
    precise float r = top * s.y + bottom * c.t.y;
    return r;
}

// asp_height_gradient by asp_red_cell.
vec2 asp_red_gradient(sampler2D tex, vec2 uv, int address_mode) {
    return asp_cell_gradient(asp_red_cell(tex, uv, address_mode));
}

#endif // ASP_HEIGHT_GLSL
