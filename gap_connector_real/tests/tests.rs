//! Integration tests (one binary): the shipped configs and URDFs, and the connector against
//! gap_connector_sim's `sim_node` acting as its ROS 2 driver, each test on its own
//! ROS_DOMAIN_ID.

mod common;
mod config_files;
mod node_cli;
mod pick_place;
mod sim_driver;
