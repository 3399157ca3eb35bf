//! The latency and bandwidth of this machine's MPI, for the scaling model in BENCHMARKS.md:
//! a ping-pong of 8 B to 4 MiB between ranks 0 and 1 (half the round trip), and the time of the
//! two small all-reduces a decomposed step makes.
//!
//!     cargo build --release --features mpi --example mpi_pingpong
//!     mpirun -np 2 target/release/examples/mpi_pingpong

use mpi::collective::{CommunicatorCollectives, SystemOperation};
use mpi::point_to_point::{Destination, Source};
use mpi::topology::Communicator;
use std::time::Instant;

fn main() {
    let universe = mpi::initialize().expect("MPI starts");
    let world = universe.world();
    let (rank, size) = (world.rank(), world.size());
    assert!(size >= 2, "run it on two ranks: mpirun -np 2 ...");
    let other = world.process_at_rank(if rank == 0 { 1 } else { 0 });
    if rank == 0 {
        println!("{:>10} {:>12} {:>12}", "bytes", "one way us", "GB/s");
    }
    for exp in [0, 4, 8, 12, 16, 19] {
        let n = 1usize << exp; // f64 words
        let mut buf = vec![1.0f64; n];
        let reps = if n < 4096 { 20000 } else { 200 };
        world.barrier();
        let t0 = Instant::now();
        for _ in 0..reps {
            if rank == 0 {
                other.send(&buf[..]);
                other.receive_into(&mut buf[..]);
            } else if rank == 1 {
                other.receive_into(&mut buf[..]);
                other.send(&buf[..]);
            }
        }
        let one_way = t0.elapsed().as_secs_f64() / reps as f64 / 2.0;
        if rank == 0 {
            let bytes = 8 * n;
            println!("{bytes:>10} {:>12.2} {:>12.2}", one_way * 1e6, bytes as f64 / one_way / 1e9);
        }
    }
    let reps = 20000;
    world.barrier();
    let t0 = Instant::now();
    let mut out = 0u8;
    for _ in 0..reps {
        world.all_reduce_into(&1u8, &mut out, SystemOperation::max());
    }
    if rank == 0 {
        println!("all-reduce of one byte on {size} ranks: {:.2} us", t0.elapsed().as_secs_f64() / reps as f64 * 1e6);
    }
}
