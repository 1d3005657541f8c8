// Ray caster, the walk (compute, one invocation per pixel of the region):
// the pixel's ray (camera_ray.glsl) from its first cell (the eye's, or the
// first entry layer's) through the face neighbours, front to back, each
// cell's segment integrated and shaded by segment.glsl (the PT pass's).
//
// Watertight by construction: each step's segment starts where the last one
// ended (z_cur) and ends at the cell's nearest exit crossing, so the ray's
// length through the mesh is covered once, whatever rounding does at faces,
// edges and vertices. The two cells of a face hold exactly negated planes
// (bivar.plan.cells), so both compute the same crossing, bit for bit. Near a
// vertex or an edge, several exits tie within rounding; the walk takes the
// one the ray leaves fastest (most negative slope), which moves it to the
// cell the ray occupies just past the tie point; should it pick a cell the
// ray only grazes, that cell's segment has length ~0 and the fields (linear
// per cell, continuous across faces) err by rounding only. A face without a
// neighbour (the boundary, a hole, an ambiguous seam) goes on at the first
// entry layer beyond the exit point (non-convex meshes re-enter).
// A cell the ray is not in just past z_cur (another of its entering planes
// lies beyond, by more than rounding: the walk got there by a tie, or by an
// entry face crossed just beside its triangle) is passed over, to the
// neighbour beyond that plane, or out of the mesh at a boundary face: a walk
// towards the ray's point, so no length is counted in a cell the ray misses
// (5e-3 in alpha on the Blunt Fin at 512^2 before) and none is dropped. A ray
// lying in a face plane follows the CPU reference's tie rule
// (camera_ray.glsl's parallel_outside) the same way: a parallel plane it is
// outside of is an entering plane at infinity, so a ray in a boundary face's
// plane is outside the mesh unless that face's inward normal is
// lexicographically positive.
// A ray that enters the mesh again while inside it (overlapping cells) is
// counted in report slot 2 (the backend refuses the image: PT draws those).
// A ray that exceeds MAX_STEPS, or stalls for MAX_STALLED steps at one point,
// is counted in report slot 0 (the backend refuses the image then).
//
// Expects: the data accessors cell_geo(i), cell_field(i), cell_mask(i),
// entry_z(k, px), entry_face(k, px), report_add(slot, n) (their definitions
// per backend: bivar.plan.interface.ray_accessors), image out_color (the region), u_layers, u_eye_cell (-1: none; perspective
// only), u_origin, u_reentry_slack, u_exit_tie; with BRICK_BOX u_brick_lo, u_brick_hi;
// and what segment.glsl needs.
int v_mask = 0;   // the cell's widget mask (what pt_vertex.glsl passes as a flat varying)
#ifdef WIDGET_MASK
bool widget_on(int i) { return ((v_mask >> i) & 1) != 0; }
#else
bool widget_on(int i) { return true; }
#endif

#include "segment.glsl"

#ifndef MAX_STEPS
#define MAX_STEPS 1048576
#endif
#ifndef MAX_STALLED
#define MAX_STALLED 512     // cells in a row without progress (a vertex has a few dozen)
#endif
#ifndef RAY_T_MIN
#define RAY_T_MIN 1e-7      // early termination: what is left can change the pixel by less
#endif

// Whether the ray crosses entry face f (4 * cell + face) at z more than the entry
// slack inside its triangle: a true entry, not one that the entry layers' slack
// let in beside a boundary edge (those also come along inside the mesh, where a
// boundary face's plane runs on beyond its triangle).
bool inside_triangle(int f, CameraRay r, float z)
{
    CellGeo d = cell_geo(f >> 2);
    vec3 x = r.Q + z * r.w;
    for (int k = 0; k < 4; ++k) {
        if (k != (f & 3) && dot(d.plane[k].xyz, x) + d.plane[k].w < u_entry_slack) return false;
    }
    return true;
}

void main()
{
    ivec2 px = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(out_color);
    if (px.x >= size.x || px.y >= size.y) return;
    vec2 pixel = vec2(px) + 0.5 + u_origin;
    CameraRay r = camera_ray(pixel);
    float z_start, z_end;
    ray_limits(r, pixel, z_start, z_end);

    vec3 C = vec3(0.0);
    float T = 1.0;
    int cell = -1, k_in = -1, layer = -1;
    float z_cur = -BV_INF;
    if (u_eye_cell >= 0) {
        cell = u_eye_cell;
        z_cur = -u_ray_depth;   // l = 0, the eye
    }
    int steps = 0, stalled = 0, drawn = 0;
    bool lost = false, overlap = false;
    // The first entry layer not accounted for yet, read once (pend_f -2: not read).
    int pending = 0, pend_f = -2;
    float pend_z = 0.0;
    for (;;) {
        if (cell < 0) {
            // The next entry into the mesh beyond z_cur (layers are sorted by z and dense).
            for (int j = layer + 1; j < u_layers; ++j) {
                int f = entry_face(j, px);
                if (f < 0) break;
                float z = entry_z(j, px);
                if (z > z_cur - u_reentry_slack) {
                    cell = f >> 2;
                    k_in = f & 3;
                    z_cur = max(z_cur, z);
                    layer = j;
                    if (j >= pending) { pending = j + 1; pend_f = -2; }
                    break;
                }
            }
            if (cell < 0) break;
        }
        if (++steps > MAX_STEPS) { lost = true; break; }
        CellGeo c = cell_geo(cell);
        // The nearest exit, and the last of the other entering planes (+inf for a
        // plane the ray runs parallel to and outside of, by the tie rule).
        float t_exit = BV_INF, slope_exit = 0.0, t_enter = -BV_INF;
        int k_exit = -1, k_enter = -1;
        // No `continue` in this loop: Mesa 22.3's llvmpipe compiled one here as a `break` in some
        // programs (approx with an error bound: the planes after k_in went unread, a ray lost).
        for (int k = 0; k < 4; ++k) {
            if (k != k_in) {
                float slope = dot(c.plane[k].xyz, r.w), h0 = c.plane[k].w + dot(c.plane[k].xyz, r.Q);
                if (slope > 0.0) {
                    float t = -h0 / slope;
                    if (t > t_enter) { t_enter = t; k_enter = k; }
                } else if (slope < 0.0) {
                    float t = -h0 / slope;
                    if (t < t_exit - u_exit_tie || (t <= t_exit + u_exit_tie && slope < slope_exit)) {
                        t_exit = t; slope_exit = slope; k_exit = k;
                    }
                } else if (parallel_outside(h0, c.plane[k].xyz)
                           && (t_enter < BV_INF || (c.next[k] >= 0 && c.next[max(k_enter, 0)] < 0))) {
                    t_enter = BV_INF; k_enter = k;   // one with a neighbour first: the ray may be there
                }
            }
        }
        if (t_enter > z_cur + u_exit_tie) {
            // Just past z_cur the ray is outside this cell, beyond plane k_enter: in the
            // neighbour across it (the shared plane's crossing is the same number there,
            // an exit beyond z_cur), or, at a boundary face, outside the mesh until its
            // next entry. The walk got here by a tie at a vertex or an edge, or by an
            // entry face crossed just beside its triangle (the entry layers' slack).
            // (There that plane is an exit, not the way in: k_in -1.)
            if (++stalled > MAX_STALLED) { lost = true; break; }
            int next = c.next[k_enter];
            cell = next >= 0 ? next >> 2 : -1;
            k_in = -1;
            continue;
        }
        if (k_exit < 0) { lost = true; break; }   // no exit: not a tetrahedron (its normals span space)
        float z_exit = max(t_exit, z_cur);
        // Entries into the mesh that this step passes: one at its start (the way in,
        // or a second face at the same edge or vertex), into this very cell (where
        // an entry beside its triangle led the walk) or just beside a triangle is
        // accounted for; one strictly inside the step, into another cell, through
        // its triangle, is a second sheet of cells over this one (overlapping
        // cells), which a walk through face neighbours never sees: counted in
        // report slot 2, and the frame refused.
        while (pending < u_layers) {
            if (pend_f == -2) {
                pend_f = entry_face(pending, px);
                pend_z = entry_z(pending, px);
            }
            if (pend_f < 0) { pending = u_layers; break; }
            if (pend_z >= z_exit - u_reentry_slack) break;
            if (pend_z > z_cur + u_reentry_slack && (pend_f >> 2) != cell && inside_triangle(pend_f, r, pend_z)) {
                overlap = true;
            }
            ++pending;
            pend_f = -2;
        }
        float a = max(z_cur, z_start), b = min(z_exit, z_end);
#ifdef BRICK_BOX
        // Sort-last bricks (bivar.core.bricks): a brick counts a segment, whole, only where its
        // midpoint lies in the brick's half-open box. The midpoint only grows along the ray (each
        // rounding is monotone), so the bricks' segments come brick by brick in the k-d order.
        vec3 mid = r.Q + (0.5 * (a + b)) * r.w;
        bool owned = all(greaterThanEqual(mid, u_brick_lo)) && all(lessThan(mid, u_brick_hi));
#else
        const bool owned = true;
#endif
        if (b > a && owned) {
            v_mask = cell_mask(cell);
            if (v_mask != 0) {
                CellField f = cell_field(cell);
                ++drawn;
                vec3 rgb;
                float alpha;
                segment_color(r, f.anchor.xyz, f.lin[0], f.lin[1], f.lin[2], f.lin[3], f.lin[4], a, b, rgb, alpha);
                C += T * rgb;
                T *= 1.0 - alpha;
                if (T < RAY_T_MIN) break;
            }
        }
        if (z_exit >= z_end) break;
        stalled = z_exit > z_cur ? 0 : stalled + 1;
        if (stalled > MAX_STALLED) { lost = true; break; }
        z_cur = z_exit;
        int next = c.next[k_exit];
        cell = next >= 0 ? next >> 2 : -1;
        k_in = next >= 0 ? next & 3 : -1;
    }
    imageStore(out_color, px, vec4(C, 1.0 - T));
    if (lost) report_add(0, 1u);
    if (overlap) report_add(2, 1u);
    report_add(1, uint(steps));
#ifdef ROW_REPORT
    // Each row's visits and segments (a define, not a uniform: Mesa compiled the walk anew, 300-450 ms,
    // whenever such a uniform's value changed between frames).
    if (px.y < RAY_REPORT_MAX_ROWS) {
        report_add(RAY_REPORT_ROWS + 2 * px.y, uint(steps));
        report_add(RAY_REPORT_ROWS + 2 * px.y + 1, uint(drawn));
    }
#endif
}
