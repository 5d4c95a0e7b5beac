//! End-to-end tests: they spawn the real `halo` binary and read what it
//! writes. Each test gets its own output folder and zenoh mission
//! namespace; the launcher picks free loopback ports and turns multicast
//! scouting off; every child is killed by a Drop guard, and every wait has
//! a timeout.

mod chaos;
mod cli;
mod coa;
mod faults;
mod flat;
mod harness;
mod hosts;
mod links;
mod mission;
mod operator;
mod reproduce;
mod safety;
mod security;
