use metasurf_core::kernels::Poly6;
use metasurf_core::DVec3;
fn main() {
    let k = Poly6::new(0.3);
    let x = DVec3::new(0.1, 0.05, -0.07);
    let e = 1e-5;
    let h = k.hessian(x);
    let fd = (k.gradient(x + DVec3::X * e) - k.gradient(x - DVec3::X * e)) / (2.0 * e);
    println!("{fd} {}", h.x_axis);
    let mut acc = glam::DMat3::ZERO;
    acc += h;
    acc *= 0.01;
    println!("{}", acc.x_axis * 100.0);
}
