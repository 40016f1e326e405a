//! The Python example controller (examples/python) joins a network; see that README.
mod common;
