// Free fall from rest for 0.2 s, the study's free_fall case (src/study/free_fall.rs) as a script:
// z(t) = -g t^2/2. The species only sets the collision time t_c = 5 ms that dt is measured in.
sim.name = "free_fall";
sim.x_min = -1.0; sim.y_min = -1.0; sim.z_min = -1.0;
sim.x_max = 1.0; sim.y_max = 1.0; sim.z_max = 1.0;
sim.gravity = vec3(0.0, 0.0, -9.81);
let s = LinearViscoelasticSpecies();
s.density = 2500.0;
let m = s.mass_from_radius(0.005);
s.set_collision_time_and_restitution(0.005, 1.0, m);
sim.add_species(s);
let p = SphericalParticle();
p.radius = 0.005;
p.position = vec3(0.0, 0.0, 0.0);
sim.add_particle(p);
sim.time_step = 1e-4;
sim.time_max = 0.2;
sim.file_type = NO_FILE;
