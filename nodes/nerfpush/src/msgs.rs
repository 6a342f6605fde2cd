//! `nerfpush msgs`: the interface types' REP 2011 type hashes and descriptions, as nerfpush_msgs
//! computes them (the same values bags and, where the DDS layer allows, endpoints carry).
use anyhow::{anyhow, Result};
use clap::Subcommand;
use nerfpush_msgs::type_hash::{all_type_hashes, type_description};

#[derive(Subcommand, Debug)]
pub enum MsgsCommand {
    /// `RIHS01_…` of every type nerfpush_msgs knows (services' and actions' derived types
    /// included), or of the ones named.
    Hashes {
        /// Full type names (`pkg/msg/T`, `pkg/srv/S_Event`, ...); none: all.
        types: Vec<String>,
        /// One JSON object, type name to hash, on stdout.
        #[arg(long)]
        json: bool,
    },
    /// A type's description in the layout of the `.json` file rosidl writes for it
    /// (`type_description_msg` and `type_hashes`).
    Describe { type_name: String },
}

pub fn run(command: MsgsCommand) -> Result<()> {
    match command {
        MsgsCommand::Hashes { types, json } => {
            let all = all_type_hashes();
            let chosen: Vec<(String, &str)> = if types.is_empty() {
                all.iter().map(|(n, h)| (n.clone(), h.as_str())).collect()
            } else {
                types
                    .iter()
                    .map(|t| {
                        let name = nerfpush_msgs::schema::normalize_type_name(t, "");
                        let h = all.get(&name).ok_or_else(|| {
                            anyhow!("unknown type {t}: `nerfpush msgs hashes` lists the known ones")
                        })?;
                        Ok((name, h.as_str()))
                    })
                    .collect::<Result<_>>()?
            };
            if json {
                let map: serde_json::Map<String, serde_json::Value> =
                    chosen.into_iter().map(|(n, h)| (n, h.into())).collect();
                println!("{}", serde_json::Value::Object(map));
            } else {
                for (n, h) in chosen {
                    println!("{n} {h}");
                }
            }
            Ok(())
        }
        MsgsCommand::Describe { type_name } => {
            let name = nerfpush_msgs::schema::normalize_type_name(&type_name, "");
            let d = type_description(&name).ok_or_else(|| {
                anyhow!("unknown type {type_name}: `nerfpush msgs hashes` lists the known ones")
            })?;
            println!("{}", d.rosidl_json());
            Ok(())
        }
    }
}
