//! `gap registry init|add|remove|list`: the user registry file that makes skill registries
//! visible to every run (`$XDG_CONFIG_HOME/gap/registries.toml`, see docs/skills.md).

use std::path::PathBuf;

use gap_executor::skills::SkillRegistry;
use gap_executor::skills::discovery::DiscoveryInputs;
use gap_executor::skills::user_config::{self, UserConfigError};

/// `gap registry` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum RegistryCommand {
    /// Creates an empty registry (skills/, tools/, policies/) at DIR and, with --add, configures it.
    Init {
        dir: PathBuf,
        /// Also add it to the user registry file.
        #[arg(long)]
        add: bool,
        /// Its name (default: the directory name).
        #[arg(long)]
        name: Option<String>,
    },
    /// Adds a registry directory to the user registry file (lowest precedence of the configured ones).
    Add {
        path: PathBuf,
        /// Its name (default: the directory name).
        #[arg(long)]
        name: Option<String>,
    },
    /// Removes a registry from the user registry file.
    Remove { name: String },
    /// Lists the configured registries and the order every run reads registries in.
    List,
}

fn config_file() -> Result<PathBuf, String> {
    DiscoveryInputs::from_env(&[])
        .user_config_file()
        .ok_or_else(|| "neither XDG_CONFIG_HOME nor HOME is set".to_string())
}

fn default_name(path: &std::path::Path) -> String {
    path.canonicalize()
        .ok()
        .and_then(|p| p.file_name().map(|n| n.to_string_lossy().to_lowercase()))
        .unwrap_or_else(|| "registry".into())
}

/// Exit codes: 0 done; 1 the operation failed (duplicate, unknown, already a registry);
/// 2 bad arguments (invalid name, not a directory).
fn exit_code(e: &UserConfigError) -> u8 {
    match e {
        UserConfigError::BadName(_) | UserConfigError::NotADirectory(_) => 2,
        _ => 1,
    }
}

/// Runs a `gap registry` subcommand; returns the exit code.
pub fn run(command: RegistryCommand) -> u8 {
    let file = match config_file() {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: {e}");
            return 2;
        }
    };
    let result = match command {
        RegistryCommand::Init { dir, add, name } => user_config::init(&dir).and_then(|()| {
            println!("initialised a registry at {}", dir.display());
            if add {
                let name = name.unwrap_or_else(|| default_name(&dir));
                let entry = user_config::add(&file, &name, &dir)?;
                println!("added '{}' ({}) to {}", entry.name, entry.path.display(), file.display());
            }
            Ok(())
        }),
        RegistryCommand::Add { path, name } => {
            let name = name.unwrap_or_else(|| default_name(&path));
            user_config::add(&file, &name, &path).map(|entry| {
                println!("added '{}' ({}) to {}", entry.name, entry.path.display(), file.display());
            })
        }
        RegistryCommand::Remove { name } => user_config::remove(&file, &name).map(|entry| {
            println!("removed '{}' ({}) from {}", entry.name, entry.path.display(), file.display());
        }),
        RegistryCommand::List => {
            list(&file);
            Ok(())
        }
    };
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e}");
            exit_code(&e)
        }
    }
}

fn list(file: &std::path::Path) {
    match user_config::entries(file) {
        Ok(entries) if entries.is_empty() => println!("{}: no registries configured", file.display()),
        Ok(entries) => {
            println!("{}:", file.display());
            for e in entries {
                println!("  {:<20} {}", e.name, e.path.display());
            }
        }
        Err(e) => println!("{e}"),
    }
    match SkillRegistry::from_env(&[]) {
        Ok(reg) => println!("read in this order:\n{}", reg.describe_roots()),
        Err(e) => println!("registry discovery: {e}"),
    }
}
