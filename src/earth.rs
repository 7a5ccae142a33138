//! Earth rotation as seen by the turntable frame (METHOD §4).

use crate::manifest::Site;

/// Earth's sidereal rotation rate, rad/s.
pub const OMEGA_EARTH_RAD_S: f64 = 7.292_115_0e-5;

/// Radians per second to degrees per hour.
pub const RAD_S_TO_DEG_H: f64 = 180.0 / std::f64::consts::PI * 3600.0;

/// The non-co-rotating Earth rate components `(ωx, ωz)` in rad/s for a site.
///
/// z is up, y the spin axis at azimuth α clockwise from north, x = y × z:
/// `ωz = ωe·sin λ`, `ωx = −ωe·cos λ·sin α`.
pub fn earth_rate_xz(site: &Site) -> (f64, f64) {
    let lat = site.latitude_deg.to_radians();
    let az = site.azimuth_deg.to_radians();
    (
        -OMEGA_EARTH_RAD_S * lat.cos() * az.sin(),
        OMEGA_EARTH_RAD_S * lat.sin(),
    )
}

/// A measured ratio may exceed 1 by rounding or noise near ±90°: up to this
/// margin it is taken as ±1, beyond it the angle is reported as NaN.
const RATIO_MARGIN: f64 = 1.01;

/// `asin` of a sine estimated from data (see [`RATIO_MARGIN`]), degrees.
fn asin_measured_deg(r: f64) -> f64 {
    if r.abs() <= RATIO_MARGIN {
        r.clamp(-1.0, 1.0).asin().to_degrees()
    } else {
        f64::NAN
    }
}

/// Latitude (deg) implied by a measured `ωz`; NaN if |ωz| exceeds the Earth
/// rate by more than 1 %.
pub fn latitude_deg(omega_z: f64) -> f64 {
    asin_measured_deg(omega_z / OMEGA_EARTH_RAD_S)
}

/// The two azimuth candidates (deg, in [0, 360)) implied by `ωx` at latitude
/// `latitude_deg`: `sin α = −ωx/(ωe·cos λ)` gives α and 180° − α, which ωx
/// alone cannot tell apart. NaN where the ratio exceeds 1 by more than 1 %.
pub fn azimuth_candidates_deg(omega_x: f64, latitude_deg: f64) -> [f64; 2] {
    let a = asin_measured_deg(-omega_x / (OMEGA_EARTH_RAD_S * latitude_deg.to_radians().cos()));
    if a.is_nan() {
        return [f64::NAN; 2];
    }
    [a.rem_euclid(360.0), (180.0 - a).rem_euclid(360.0)]
}
