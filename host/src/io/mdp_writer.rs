//! The writer of the MDP file: an [`MdpFile`] as `active-irl/mdp-v1` JSON.

use serde_json::{Map, Value};

use super::{MDP_FORMAT, MdpFile, RewardData};

impl MdpFile {
    /// This MDP as an `active-irl/mdp-v1` JSON object (read back by [`parse_mdp`](super::parse_mdp)).
    ///
    /// Numbers are written in the shortest decimal form that reads back as the same `f32`.
    /// Never panics, even on inconsistent fields (which the checked constructors rule out).
    pub fn to_json_value(&self) -> Value {
        let num_actions = self.num_actions();
        let mut transitions = Vec::with_capacity(self.num_states.min(self.run_end.len()));
        let mut start = 0usize;
        for x in 0..self.num_states {
            let mut lists = Vec::with_capacity(num_actions);
            for a in 0..num_actions {
                let row = x.saturating_mul(num_actions).saturating_add(a);
                let end = self.run_end.get(row).map_or(start, |&e| e as usize);
                let next = self.next.get(start..end).unwrap_or(&[]);
                let prob = self.prob.get(start..end).unwrap_or(&[]);
                let list: Vec<Value> = next
                    .iter()
                    .zip(prob)
                    .map(|(&y, &p)| Value::Array(vec![Value::from(y), f32_value(p)]))
                    .collect();
                lists.push(Value::Array(list));
                start = end;
            }
            transitions.push(Value::Array(lists));
        }

        let mut object = Map::new();
        object.insert("format".into(), Value::from(MDP_FORMAT));
        object.insert("gamma".into(), f32_value(self.gamma));
        object.insert(
            "actions".into(),
            Value::Array(
                self.actions
                    .iter()
                    .map(|n| Value::from(n.as_str()))
                    .collect(),
            ),
        );
        object.insert("num_states".into(), Value::from(self.num_states));
        object.insert("transitions".into(), Value::Array(transitions));
        match &self.reward {
            Some(RewardData::State(values)) => {
                object.insert("reward".into(), f32_list(values));
            }
            Some(RewardData::StateAction(values)) => {
                let rows = values.chunks(num_actions.max(1)).map(f32_list).collect();
                object.insert("reward".into(), Value::Array(rows));
            }
            None => {}
        }
        if let Some(features) = &self.features {
            let rows = features
                .values
                .chunks(features.num_params.max(1))
                .map(f32_list)
                .collect();
            object.insert("features".into(), Value::Array(rows));
        }
        if let Some(grid) = self.grid {
            let mut grid_object = Map::new();
            grid_object.insert("width".into(), Value::from(grid.width));
            grid_object.insert("height".into(), Value::from(grid.height));
            object.insert("grid".into(), Value::Object(grid_object));
        }
        if let Some(names) = &self.state_names {
            object.insert(
                "state_names".into(),
                Value::Array(names.iter().map(|n| Value::from(n.as_str())).collect()),
            );
        }
        Value::Object(object)
    }
}

/// `v` as a JSON number in the shortest decimal form that reads back as the same `f32`
/// (`null` when not finite).
fn f32_value(v: f32) -> Value {
    let short: f64 = v.to_string().parse().unwrap_or(f64::from(v));
    let decimal = if short as f32 == v {
        short
    } else {
        f64::from(v)
    };
    Value::from(decimal)
}

fn f32_list(values: &[f32]) -> Value {
    Value::Array(values.iter().map(|&v| f32_value(v)).collect())
}
