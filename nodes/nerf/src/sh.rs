//! The view-direction encoding both the model's forward pass and the fused training step use.

/// Spherical harmonics of degree 4 (16 coefficients) of a unit direction, as Instant-NGP encodes it.
pub fn sh4(d: [f32; 3], out: &mut [f32]) {
    let [x, y, z] = d;
    let (xy, yz, xz, x2, y2, z2) = (x * y, y * z, x * z, x * x, y * y, z * z);
    out[0] = 0.282_094_8;
    out[1] = -0.488_602_5 * y;
    out[2] = 0.488_602_5 * z;
    out[3] = -0.488_602_5 * x;
    out[4] = 1.092_548_4 * xy;
    out[5] = -1.092_548_4 * yz;
    out[6] = 0.946_174_7 * z2 - 0.315_391_57;
    out[7] = -1.092_548_4 * xz;
    out[8] = 0.546_274_2 * (x2 - y2);
    out[9] = 0.590_043_6 * y * (-3.0 * x2 + y2);
    out[10] = 2.890_611_4 * xy * z;
    out[11] = 0.457_045_8 * y * (1.0 - 5.0 * z2);
    out[12] = 0.373_176_33 * z * (5.0 * z2 - 3.0);
    out[13] = 0.457_045_8 * x * (1.0 - 5.0 * z2);
    out[14] = 1.445_305_7 * z * (x2 - y2);
    out[15] = 0.590_043_6 * x * (-x2 + 3.0 * y2);
}
