// contact (imported by the passes whose WGSL has the line `// #import contact`, which bind `contact` and `pword`):
// the table of `[[contacts]]` (src/contact.rs), entry a * n_bodies + b for bodies a and b: the thermal contact
// conductance h_c (W/(m^2 K), >= 0) of a pair with one, CONTACT_CONTINUUM for a pair in ideal contact.
const CONTACT_CONTINUUM: f32 = -1.0;

// The contact conductance between the particles of words wi and wj; CONTACT_CONTINUUM when they are one medium.
fn contact_h(wi: u32, wj: u32) -> f32 {
    let bi = wi >> PW_BODY_SHIFT;
    let bj = wj >> PW_BODY_SHIFT;
    if (bi == bj) {
        return CONTACT_CONTINUUM;
    }
    return contact[bi * P.n_bodies + bj];
}
