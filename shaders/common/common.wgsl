// Shared WGSL for every splat compute pass: the uniform parameter block, the status word, the SPH kernels, the
// spatial hash, and the small dense linear algebra of the correction (4x4 inverse, condition number).
// The host prepends this file to each pass (src/gpu/passes.rs). Shared with Rust: src/gpu/layout.rs (the structs,
// status slots) and src/reference/ (f64 twins).

// Params (the uniform block of every pass), Material (an element of the materials buffer) and Step (the time step,
// which lives on the GPU so that steps run without host round trips): declared once in src/gpu/layout.rs
// (`shared_struct!`, where each member is documented), which puts their WGSL declarations here.
// #import shared_structs

const PARAM_AV_COMPRESSION_ONLY: u32 = 1u;

const EOS_LINEAR: u32 = 0u;
const EOS_TAIT: u32 = 1u;

// Particle word: material id, flags and body id packed in a u32.
const PW_MATERIAL_MASK: u32 = 0xffu;
const PW_FIXED: u32 = 0x100u;
const PW_LIQUID: u32 = 0x200u;
const PW_MELTED: u32 = 0x400u;   // has been liquid (phase history)
const PW_HOLD_T: u32 = 0x800u;   // temperature held (isothermal wall)
const PW_REFERENCED: u32 = 0x1000u; // a solid with a reference configuration for the hourglass restraint
const PW_BODY_SHIFT: u32 = 16u;

fn pw_material(w: u32) -> u32 {
    return w & PW_MATERIAL_MASK;
}

fn pw_fixed(w: u32) -> bool {
    return (w & PW_FIXED) != 0u;
}

fn pw_liquid(w: u32) -> bool {
    return (w & PW_LIQUID) != 0u;
}

// Temperature (deg C) and liquid fraction from the specific enthalpy H (J/kg, zero at 0 deg C solid) of the
// enthalpy method (docs/method.md section 3): solid H <= c_p T_m; mushy at T_m up to c_p T_m + L; liquid above.
fn phase_of(m: Material, h: f32) -> vec2<f32> {
    let hs = m.heat_capacity * m.melting_temperature;
    if (h <= hs) {
        return vec2<f32>(h / m.heat_capacity, 0.0);
    }
    if (h < hs + m.latent_heat) {
        return vec2<f32>(m.melting_temperature, (h - hs) / m.latent_heat);
    }
    return vec2<f32>((h - m.latent_heat) / m.heat_capacity, 1.0);
}

// Pressure from the equation of state, with the tension cutoff (docs/method.md section 2).
fn eos_pressure(m: Material, rho: f32) -> f32 {
    return eos_pressure_lo(m, rho, 0.0);
}

// Below this |x| the quartic Taylor series of expm1 and log1p are used: their first neglected terms are x^5/120
// and x^5/5, at most 8e-11 and 2e-9 of the result at |x| = 1e-2, below f32 rounding (6e-8). Beyond it,
// exp(x) - 1 and log(1 + x) lose at most 6e-8 / |x| < 6e-6 relative.
const SERIES_MAX: f32 = 1e-2;

// e^x - 1 without the cancellation of exp(x) - 1 at small x.
fn expm1_f(x: f32) -> f32 {
    if (abs(x) < SERIES_MAX) {
        return x * (1.0 + x * (0.5 + x * (1.0 / 6.0 + x / 24.0)));
    }
    return exp(x) - 1.0;
}

// ln(1 + x) without the rounding of 1 + x at small x.
fn log1p_f(x: f32) -> f32 {
    if (abs(x) < SERIES_MAX) {
        return x * (1.0 - x * (0.5 - x * (1.0 / 3.0 - x / 4.0)));
    }
    return log(1.0 + x);
}

// p(rho) of a density carried as rho + rho_lo (material.wgsl keeps the remainder that rho cannot hold): the
// compression delta = rho / rho0 - 1 = ((rho - rho0) + rho_lo) / rho0, where rho - rho0 is exact near rho0, so the
// pressure resolves density changes far below an ulp of rho (at K = 467 GPa an ulp of rho is 28 kPa).
fn eos_pressure_lo(m: Material, rho: f32, rho_lo: f32) -> f32 {
    let delta = ((rho - m.rho0) + rho_lo) / m.rho0;
    var p = m.bulk * delta;
    if (m.eos == EOS_TAIT) {
        p = m.bulk / m.gamma * expm1_f(m.gamma * log1p_f(delta));
    }
    return max(p, m.p_floor);
}

// Rows of the symmetric stress sigma = -p I + s from the packed deviator (xx, yy, zz, xy | xz, yz, eps_p, -).
fn sigma_rows(a: vec4<f32>, b: vec4<f32>, p: f32) -> array<vec3<f32>, 3> {
    return array<vec3<f32>, 3>(vec3<f32>(a.x - p, a.w, b.x), vec3<f32>(a.w, a.y - p, b.y), vec3<f32>(b.x, b.y, a.z - p));
}

const KERNEL_WENDLAND_C2: u32 = 0u;
const KERNEL_CUBIC_SPLINE: u32 = 1u;
const PI: f32 = 3.14159265358979;

// Status word: slots of an atomic<u32> array, read back by the host on every readback (src/gpu/status.rs).
const ST_FLAGS: u32 = 0u;          // bit set of FLAG_*
const ST_FALLBACK: u32 = 1u;       // particles on the plain-kernel fallback path in the last correction pass
const ST_OVERFLOW: u32 = 2u;       // particles whose neighbour list overflowed max_nbr
const ST_NAN: u32 = 3u;            // non-finite values met (inputs or results)
const ST_MAX_NBR: u32 = 4u;        // largest neighbour count seen (before truncation)
const ST_BAD_POS: u32 = 5u;        // particles with a non-finite position
const ST_BAD_ID: u32 = 6u;         // smallest id of a particle with a non-finite state (reset to 0xffffffff)
const ST_BAD_FIELD: u32 = 7u;      // BAD_* bits: which fields were non-finite
const ST_DT_CAND: u32 = 8u;        // f32 bits of the smallest stable dt candidate (reset to FLT_MAX bits)
const ST_TAIL: u32 = 9u;           // particles with more candidates than their list or mask holds
const ST_TIGHT: u32 = 15u;         // particles whose list holds only their neighbours (kept over status resets)
const ST_SLOTS: u32 = 16u;

const BAD_POSITION: u32 = 1u;
const BAD_VELOCITY: u32 = 2u;
const BAD_ACCELERATION: u32 = 4u;
const BAD_DENSITY: u32 = 8u;
const BAD_STRESS: u32 = 16u;
const BAD_ENERGY: u32 = 32u;
const BAD_HEAT: u32 = 64u;
const FLT_MAX_BITS: u32 = 0x7f7fffffu;

const FLAG_NAN: u32 = 1u;
const FLAG_NBR_OVERFLOW: u32 = 2u;
const FLAG_FALLBACK: u32 = 4u;
const FLAG_BAD_POS: u32 = 8u;

const WG: u32 = 256u;              // workgroup size of every 1D pass (must match WORKGROUP_SIZE in src/gpu/passes.rs)

// Linear thread index of a (possibly 2D) dispatch: the host splits dispatches wider than the per-dimension limit.
fn linear_index(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.x + gid.y * nwg.x * WG;
}

// Remainder of the compensated sum t = a + b (Knuth's TwoSum, a >= b in magnitude not needed): a + b = t + lo
// exactly. `unit` is the uniform block's runtime 1.0 (Params.unit): multiplying by it keeps shader compilers that
// reassociate floating point (llvmpipe does: measured, the plain form compiled to lo = 0) from folding it to zero.
fn two_sum_lo(a: f32, b: f32, t: f32, unit: f32) -> f32 {
    let tu = t * unit;
    let bv = tu - a;
    let av = tu - bv;
    return (a - av) + (b - bv);
}

fn is_finite_f(x: f32) -> bool {
    // NaN fails every comparison; +-Inf exceeds the largest finite f32.
    return abs(x) <= 3.4028234e38;
}

fn is_finite_v3(v: vec3<f32>) -> bool {
    return is_finite_f(v.x) && is_finite_f(v.y) && is_finite_f(v.z);
}

// ---------------------------------------------------------------------------------------------------------------
// Kernels, support radius 2h. Returns (W, dW/dr / r): the gradient with respect to r = x_j - x_i is
// (dW/dr / r) * r, finite at r = 0.
// Wendland C2 in 3D: W = 21 / (16 pi h^3) (1 - q/2)^4 (2q + 1), q = r / h (Wendland 1995; Dehnen & Aly 2012).
// Cubic B-spline in 3D: W = 1 / (pi h^3) {1 - 3q^2/2 + 3q^3/4 (q < 1); (2 - q)^3 / 4 (1 <= q < 2)} (Monaghan 1992).
fn kernel_wf(r: f32, h: f32, kind: u32) -> vec2<f32> {
    let q = r / h;
    if (q >= 2.0) {
        return vec2<f32>(0.0, 0.0);
    }
    let h3 = h * h * h;
    if (kind == KERNEL_CUBIC_SPLINE) {
        let sigma = 1.0 / (PI * h3);
        if (q < 1.0) {
            let w = sigma * (1.0 - 1.5 * q * q + 0.75 * q * q * q);
            let f = sigma * (-3.0 + 2.25 * q) / (h * h);
            return vec2<f32>(w, f);
        }
        let t = 2.0 - q;
        let w = sigma * 0.25 * t * t * t;
        let f = sigma * (-0.75 * t * t) / (q * h * h);
        return vec2<f32>(w, f);
    }
    let alpha = 21.0 / (16.0 * PI * h3);
    let t = 1.0 - 0.5 * q;
    let t3 = t * t * t;
    let w = alpha * t3 * t * (2.0 * q + 1.0);
    let f = -5.0 * alpha * t3 / (h * h);
    return vec2<f32>(w, f);
}

// The weight 2 lambda_j / (lambda_i + lambda_j) of a neighbour's temperature difference in the temperature gradient
// (1 for equal conductivities): exact gradients of a flux-continuous piecewise-linear profile across an interface
// between materials halfway between the two particles. Twin: src/reference/operators.rs::harmonic_weight.
fn harmonic_weight(li: f32, lj: f32) -> f32 {
    if (li == lj || !(li + lj > 0.0)) {
        return 1.0;
    }
    return 2.0 * lj / (li + lj);
}

// The 4-vector w_ij = (W, grad_r W) at r = x_j - x_i (docs/method.md section 1).
fn kernel_w4(d: vec3<f32>, h: f32, kind: u32) -> vec4<f32> {
    let r = sqrt(dot(d, d));
    let wf = kernel_wf(r, h, kind);
    return vec4<f32>(wf.x, wf.y * d);
}

// Corrected weight psi_ij = V_j B_i w_ij for a pair, from the matrix of the particle that owns the sum (B_i), the
// neighbour's volume and d = x_j - x_i. Both threads of a pair call this with identical arguments for the same
// weight, so the pair terms of the adjoint cancel bit for bit.
fn pair_psi(b: mat4x4<f32>, vol_j: f32, d: vec3<f32>, h: f32, kind: u32) -> vec4<f32> {
    return vol_j * (b * kernel_w4(d, h, kind));
}

// The two gradient weights of a pair (i, j): g_ij = (V_j B_i w(x_j - x_i))[1..3], owned by i, and
// g_ji = (V_i B_j w(x_i - x_j))[1..3], owned by j. Every thread evaluates each from the same arguments, so the pair
// terms of the adjoint cancel bit for bit between the two threads of a pair.
struct PairWeights {
    g_ij: vec3<f32>,
    g_ji: vec3<f32>,
}

// One kernel evaluation serves both weights: w(x_i - x_j) = (W, -grad W) of w(x_j - x_i) exactly (r and W are even
// in d, the gradient odd, and IEEE negation and a - b = -(b - a) are exact), so this equals
// (pair_psi(bi, vol_j, xj - xi).yzw, pair_psi(bj, vol_i, xi - xj).yzw) bit for bit.
fn pair_weights(bi: mat4x4<f32>, bj: mat4x4<f32>, vol_i: f32, vol_j: f32, xi: vec3<f32>, xj: vec3<f32>, h: f32,
                kind: u32) -> PairWeights {
    let w = kernel_w4(xj - xi, h, kind);
    let w_back = vec4<f32>(w.x, -w.yzw);
    return PairWeights((vol_j * (bi * w)).yzw, (vol_i * (bj * w_back)).yzw);
}

// ---------------------------------------------------------------------------------------------------------------
// Cell grid (docs/method.md section 6). Base cells of size (2h + skin) / 2, so the 5 x 5 x 5 cells around a particle's
// cell hold everything within 2h + skin of it. Cell coordinates are clamped to +-CELL_CLAMP, then into the region of
// interest (a particle flown arbitrarily far lands in a border cell; distances decide, so the search stays exact).
// The grid spans the occupied box of base cells, coarsened by an integer factor when it would exceed the cell
// capacity; cells are numbered linearly, x fastest, so a row of 5 cells along x is one contiguous range of slots.
const CELL_CLAMP: f32 = 1.0e9;

// Header words of the `cells` buffer; the exclusive cell starts follow at G_START.
const G_MIN: u32 = 0u;      // 3 words: biased atomic minimum of the base cell coordinates
const G_MAX: u32 = 3u;      // 3 words: biased atomic maximum
const G_DIMS: u32 = 6u;     // 3 words: grid cells along x, y, z
const G_ORIGIN: u32 = 9u;   // 3 words: base cell of grid cell 0 (i32 bits)
const G_COARSE: u32 = 12u;  // base cells per grid cell along each axis
const G_NCELLS: u32 = 13u;  // grid cells in use
const G_SORTS: u32 = 14u;   // re-sorts so far
const G_RESORT: u32 = 15u;  // 1: the current step re-sorts
const G_MOVED: u32 = 16u;   // f32 bits: bound on any particle's displacement since the last sort, m
const G_STEPMAX: u32 = 17u; // f32 bits: largest displacement of the current step (drift), m
const G_ARGS: u32 = 20u;    // 12 words: the search's indirect dispatch sizes (x, y, z) per particle, per cell,
                            // per scan block and single, written by the host; grid_plan copies them or zeros
const ARG_PARTICLES: u32 = 0u;
const ARG_CELLS: u32 = 3u;
const ARG_BLOCKS: u32 = 6u;
const ARG_ONE: u32 = 9u;
const G_START: u32 = 64u;   // first cell start (256 bytes: a storage-offset alignment)
// Reach of the search in grid cells on each side, and the rows of 2 NBR_REACH + 1 cells it visits.
const NBR_REACH: i32 = 2;
const NBR_ROWS: u32 = 25u;

// Base cell of position p (non-finite: the origin's), clamped into the region of interest [lo, hi].
fn base_cell(p_in: vec3<f32>, inv_cell: f32, lo: vec3<i32>, hi: vec3<i32>) -> vec3<i32> {
    var p = p_in;
    if (!is_finite_v3(p)) {
        p = vec3<f32>(0.0);
    }
    let c = vec3<i32>(clamp(floor(p * inv_cell), vec3<f32>(-CELL_CLAMP), vec3<f32>(CELL_CLAMP)));
    return clamp(c, lo, hi);
}

// Order-preserving map of i32 onto u32 (for atomic min/max of signed cell coordinates).
fn bias_i32(x: i32) -> u32 {
    return bitcast<u32>(x) ^ 0x80000000u;
}

fn unbias_i32(x: u32) -> i32 {
    return bitcast<i32>(x ^ 0x80000000u);
}

// ---------------------------------------------------------------------------------------------------------------
// Dense 4x4 algebra of the correction (docs/method.md section 1).

// Inverse by Gauss-Jordan elimination with partial pivoting. Returns false when a pivot is zero or non-finite.
struct Inv4 {
    m: mat4x4<f32>,
    ok: bool,
}

fn invert4(a_in: mat4x4<f32>) -> Inv4 {
    // Row-major working copy: a[r][c] = a_in[c][r] (WGSL matrices are column-major).
    var a: array<array<f32, 4>, 4>;
    var inv: array<array<f32, 4>, 4>;
    for (var r = 0u; r < 4u; r++) {
        for (var c = 0u; c < 4u; c++) {
            a[r][c] = a_in[c][r];
            inv[r][c] = select(0.0, 1.0, r == c);
        }
    }
    var ok = true;
    for (var col = 0u; col < 4u; col++) {
        var piv = col;
        var best = abs(a[col][col]);
        for (var r = col + 1u; r < 4u; r++) {
            if (abs(a[r][col]) > best) {
                best = abs(a[r][col]);
                piv = r;
            }
        }
        if (!(best > 0.0) || !is_finite_f(best)) {
            ok = false;
            break;
        }
        if (piv != col) {
            for (var c = 0u; c < 4u; c++) {
                let t = a[col][c];
                a[col][c] = a[piv][c];
                a[piv][c] = t;
                let u = inv[col][c];
                inv[col][c] = inv[piv][c];
                inv[piv][c] = u;
            }
        }
        let s = 1.0 / a[col][col];
        for (var c = 0u; c < 4u; c++) {
            a[col][c] *= s;
            inv[col][c] *= s;
        }
        for (var r = 0u; r < 4u; r++) {
            if (r != col) {
                let f = a[r][col];
                for (var c = 0u; c < 4u; c++) {
                    a[r][c] -= f * a[col][c];
                    inv[r][c] -= f * inv[col][c];
                }
            }
        }
    }
    var out: mat4x4<f32>;
    for (var c = 0u; c < 4u; c++) {
        out[c] = vec4<f32>(inv[0][c], inv[1][c], inv[2][c], inv[3][c]);
    }
    return Inv4(out, ok);
}

// Eigenvalues of a symmetric 4x4 matrix by cyclic Jacobi rotations (JACOBI_SWEEPS sweeps; 4x4 converges to f32
// precision in 4-5, the count leaves margin). Returns them unordered.
const JACOBI_SWEEPS: u32 = 8u;
// Squared relative size of the off-diagonal part at which the sweeps stop: (f32 machine epsilon 2^-23)^2.
const JACOBI_TOL2: f32 = 1.4210855e-14;

fn sym_eigenvalues4(m: mat4x4<f32>) -> vec4<f32> {
    var a: array<array<f32, 4>, 4>;
    for (var r = 0u; r < 4u; r++) {
        for (var c = 0u; c < 4u; c++) {
            a[r][c] = m[c][r];
        }
    }
    for (var sweep = 0u; sweep < JACOBI_SWEEPS; sweep++) {
        // Converged when the off-diagonal part is below f32 rounding of the diagonal (the classical stopping test
        // of cyclic Jacobi, Golub & Van Loan, Matrix Computations, section 8.5): most particles' M^T M is nearly
        // diagonal and stops after one sweep.
        var off = 0.0;
        var dia = 0.0;
        for (var p = 0u; p < 4u; p++) {
            dia += a[p][p] * a[p][p];
            for (var q = p + 1u; q < 4u; q++) {
                off += a[p][q] * a[p][q];
            }
        }
        if (off <= JACOBI_TOL2 * dia) {
            break;
        }
        for (var p = 0u; p < 3u; p++) {
            for (var q = p + 1u; q < 4u; q++) {
                let apq = a[p][q];
                if (apq == 0.0) {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
                let t = sign(theta + select(0.0, 1.0, theta == 0.0)) / (abs(theta) + sqrt(theta * theta + 1.0));
                let c = 1.0 / sqrt(t * t + 1.0);
                let s = t * c;
                for (var k = 0u; k < 4u; k++) {
                    let akp = a[k][p];
                    let akq = a[k][q];
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for (var k = 0u; k < 4u; k++) {
                    let apk = a[p][k];
                    let aqk = a[q][k];
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
            }
        }
    }
    return vec4<f32>(a[0][0], a[1][1], a[2][2], a[3][3]);
}

// The h-scaled matrix M = S T S^-1, S = diag(1, h, h, h): all entries O(1) whatever the unit of length, so both
// the condition number and the elimination are meaningful (the SI-unit T mixes entries ~1/dx and ~dx, and partial
// pivoting on it loses digits).
fn scale_h(t: mat4x4<f32>, h: f32) -> mat4x4<f32> {
    let s = vec4<f32>(1.0, h, h, h);
    var m: mat4x4<f32>;
    for (var c = 0u; c < 4u; c++) {
        for (var r = 0u; r < 4u; r++) {
            m[c][r] = t[c][r] * s[r] / s[c];
        }
    }
    return m;
}

// Inverse of scale_h: T^-1 = S^-1 M^-1 S.
fn unscale_h(minv: mat4x4<f32>, h: f32) -> mat4x4<f32> {
    let s = vec4<f32>(1.0, h, h, h);
    var b: mat4x4<f32>;
    for (var c = 0u; c < 4u; c++) {
        for (var r = 0u; r < 4u; r++) {
            b[c][r] = minv[c][r] * s[c] / s[r];
        }
    }
    return b;
}

// 2-norm condition number of the scaled matrix M: sqrt(lambda_max / lambda_min) of M^T M. Returns 3.4e38 when
// M^T M is numerically singular.
fn scaled_condition(m: mat4x4<f32>) -> f32 {
    let ev = sym_eigenvalues4(transpose(m) * m);
    let lmax = max(max(ev.x, ev.y), max(ev.z, ev.w));
    let lmin = min(min(ev.x, ev.y), min(ev.z, ev.w));
    if (!(lmin > 0.0) || !is_finite_f(lmax)) {
        return 3.4e38;
    }
    return sqrt(lmax / lmin);
}
