//! placeholder
use crate::actor::SmFunction;
use crate::error::Result;
use crate::sm::FunctionEnv;
pub fn create(_params: &toml::Table, _env: &mut FunctionEnv) -> Result<Box<dyn SmFunction>> { todo!() }
