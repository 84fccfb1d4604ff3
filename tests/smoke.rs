mod common;
use common::*;

#[test]
fn smoke_linear_field() {
    let ctx = gpu();
    let dx = 1.0;
    let p = lattice([8, 8, 8], dx, [0.0; 3]);
    let pf = to_f32(&p);
    let vol = vec![1.0f32; p.len()];
    let cfg = config(1.2 * dx);
    let mut e = engine(&ctx, &cfg, &pf, &vol);
    let st = e.read_status().unwrap();
    println!("{st:?}");
    let f: Vec<f32> = p.iter().map(|x| (1.0 + 2.0 * x[0] - 3.0 * x[1] + 0.5 * x[2]) as f32).collect();
    let g = e.grad_scalar(&f).unwrap();
    let mut worst = 0.0f64;
    for (i, gi) in g.iter().enumerate() {
        worst = worst.max((gi[0] as f64 - f[i] as f64).abs()).max((gi[1] as f64 - 2.0).abs());
    }
    println!("worst {worst:e}; g0 {:?}", g[0]);
    let c = e.condition().unwrap();
    println!("cond interior {} corner {}", c[4 + 8 * 4 + 64 * 4], c[0]);
}
