// A single head-on bounce on a wall, the study's normal_wall case (src/study/normal_wall.rs) as a
// script: r = 5 mm, v = 0.1 m/s, t_c = 5 ms and e = 0.88 for the wall contact (M = 2m).
const gap = 1.5e-4;            // initial gap between particle and wall (m): 0.3 v t_c
sim.name = "bounce";
sim.x_min = -1.0; sim.y_min = -1.0; sim.z_min = -1.0;
sim.x_max = 1.0; sim.y_max = 1.0; sim.z_max = 1.0;
let s = LinearViscoelasticSpecies();
s.density = 2500.0;
let m = s.mass_from_radius(0.005);
s.set_collision_time_and_restitution(0.005, 0.88, 2.0 * m);
sim.add_species(s);
let w = InfiniteWall();
w.set(vec3(0.0, 0.0, -1.0), vec3(0.0, 0.0, 0.0));
sim.add_wall(w);
let p = SphericalParticle();
p.radius = 0.005;
p.position = vec3(0.0, 0.0, 0.005 + gap);
p.velocity = vec3(0.0, 0.0, -0.1);
sim.add_particle(p);
sim.time_step = 1e-4;
sim.time_max = 0.015;
sim.file_type = NO_FILE;

// the rebound speed over the impact speed
fn restitution(sim) {
    sim.particle(0).velocity.z / 0.1
}
