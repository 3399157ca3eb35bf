//! Time a script's scene without outputs (its callbacks run): `cargo run --release --example
//! probe -- SCRIPT STEPS [NAME=VALUE...]` (`skin=K` fixes the Verlet skin at K r_max).
use dem::script::{Limits, ScriptHost};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let steps: usize = args[2].parse().unwrap();
    let mut skin = None;
    let sets: Vec<(String, String)> = args[3..]
        .iter()
        .filter_map(|a| {
            let (n, v) = a.split_once('=').unwrap();
            if n == "skin" {
                skin = Some(v.parse::<f64>().unwrap());
                None
            } else {
                Some((n.into(), v.into()))
            }
        })
        .collect();
    let mut h =
        ScriptHost::load_file(std::path::Path::new(&args[1]), std::path::Path::new("/tmp/o"), &sets, Limits::default())
            .unwrap();
    let sim = h.simulation().clone();
    if let Some(k) = skin {
        let r = sim.borrow().particles.radius_range().1;
        sim.borrow_mut().contacts.neighbors.skin = k * r;
        sim.borrow_mut().contacts.skin_auto = false;
    }
    sim.borrow_mut().prepare().unwrap();
    let t = std::time::Instant::now();
    let mut ctl = dem::run::RunControl { max_steps: Some(steps as u64), final_write: false, ..Default::default() };
    dem::run::run(&sim, &mut dem::io::OutputWriter::disabled(), &mut h.hooks(), &mut ctl).unwrap();
    let el = t.elapsed().as_secs_f64();
    let s = sim.borrow();
    let contacts = s.contact_records().len();
    println!(
        "{}: {} particles, {steps} steps in {el:.3} s: {:.2} M ps/s, {:.1} ns/ps; builds {}, pairs {}, skin {:.3} r_max, contacts/particle {:.2}, threads {}",
        s.name,
        s.particles.len(),
        s.particles.len() as f64 * steps as f64 / el / 1e6,
        el * 1e9 / (steps * s.particles.len()) as f64,
        s.contacts.neighbors.builds,
        s.contacts.neighbors.pairs.len(),
        s.contacts.neighbors.skin / s.particles.radius_range().1,
        contacts as f64 / s.particles.len() as f64,
        rayon::current_num_threads()
    );
}
