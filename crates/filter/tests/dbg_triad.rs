mod sim;
use nalgebra::Matrix3;
use sim::{attitude_error, eskf_config, Sensors, Sim};
use triaid_filter::measurement::VectorNoise;
use triaid_filter::{AttitudeFilter, Eskf, TriadFilter, TriadFilterConfig, Variant};
#[test]
fn dbg() {
    let s = Sensors::default();
    let mut c = TriadFilterConfig::<f64>::default();
    c.triad.accel_noise = VectorNoise::white(s.accel_std);
    c.triad.mag_noise = VectorNoise::white(s.mag_std);
    let mut f = TriadFilter::new(c).unwrap();
    let mut ec = eskf_config(Variant::EskfTriaid, &s);
    ec.gravity = None;
    ec.heading = None;
    let mut g = Eskf::new(ec).unwrap();
    let mut sim = Sim::new(s, 1);
    let first = sim.first().sample;
    f.update(&first).unwrap();
    g.update(&first).unwrap();
    let mut nees = [0.0; 2];
    for k in 0..20000 {
        let st = sim.advance();
        f.update(&st.sample).unwrap();
        g.update(&st.sample).unwrap();
        let pf: Matrix3<f64> = f.attitude_covariance().unwrap();
        let pg: Matrix3<f64> = g.attitude_covariance().unwrap();
        let ef = attitude_error(&f.nav_from_body().unwrap(), &st.truth);
        let eg = attitude_error(&g.nav_from_body().unwrap(), &st.truth);
        nees[0] += (ef.transpose() * pf.try_inverse().unwrap() * ef)[(0, 0)];
        nees[1] += (eg.transpose() * pg.try_inverse().unwrap() * eg)[(0, 0)];
        if k % 5000 == 0 { println!("k {k} dq {:e} dP {:e} |P| {:e}", f.nav_from_body().unwrap().angle_to(&g.nav_from_body().unwrap()), (pf - pg).norm(), pf.norm()); }
    }
    println!("NEES {:?}", nees.map(|x| x / 20000.0));
}
