// The cost model's counters (issue 39): what a fragment's search costs on
// any device, counted in the shader. The renderer defines ASP_COST_COUNTERS
// for the fragment stage of the analysis variant only (with ASP_ANALYSIS;
// render::pipelines); everywhere else every hook below expands to nothing,
// so a timed variant's SPIR-V is the one built without the hooks
// (tests/cost_model.rs compares the bytes).
//
// Hooks, one statement each beside the texture instruction(s) they count:
//   ASP_COUNT_FETCH(n): n texelFetch;
//   ASP_COUNT_GATHER(n): n textureGather (one instruction, four texels);
//   ASP_COUNT_SAMPLE(n): n filtered samples (texture, textureGrad).
// The search's steps are asp_iterations (common/outputs.glsl): one per
// height sample a march, refinement or shadow loop takes, one per node test
// of maxmip's traversal, one per cone step or bisection.
// Written in the analysis variant to location 3, o_cost: (fetches,
// gathers, filtered samples, steps) of the fragment that wrote the pixel.
#ifndef ASP_COST_GLSL
#define ASP_COST_GLSL

#ifdef ASP_COST_COUNTERS
float asp_cost_fetches = 0.0;
float asp_cost_gathers = 0.0;
float asp_cost_samples = 0.0;
#define ASP_COUNT_FETCH(n) asp_cost_fetches += float(n)
#define ASP_COUNT_GATHER(n) asp_cost_gathers += float(n)
#define ASP_COUNT_SAMPLE(n) asp_cost_samples += float(n)
#else
#define ASP_COUNT_FETCH(n)
#define ASP_COUNT_GATHER(n)
#define ASP_COUNT_SAMPLE(n)
#endif

#endif // ASP_COST_GLSL
