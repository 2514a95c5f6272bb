//! Random mutations and truncations of a valid ASE file never panic: the loader returns a
//! scene or an error naming a position.

use std::path::Path;

use ase_scene as ase;
use proptest::prelude::*;

const VALID: &str = r#"*3DSMAX_ASCIIEXPORT 200
*SCENE { *SCENE_FIRSTFRAME 0 *SCENE_LASTFRAME 10 *SCENE_TICKSPERFRAME 160 *SCENE_BACKGROUND_STATIC 0.1 0.2 0.3 }
*MATERIAL_LIST { *MATERIAL_COUNT 2
  *MATERIAL 0 { *MATERIAL_NAME "m" *MATERIAL_DIFFUSE 1 1 1 *MAP_DIFFUSE { *BITMAP "a\b.png" *UVW_ANGLE 0.5 *MAP_GENERIC { *BITMAP "c" } } }
  *MATERIAL 1 { *NUMSUBMTLS 2 *SUBMATERIAL 0 { *MATERIAL_NAME "s0" } *SUBMATERIAL 1 { *MATERIAL_NAME "s1" } }
}
*GEOMOBJECT { *NODE_NAME "box"
  *NODE_TM { *NODE_NAME "box" *TM_ROW0 0 1 0 *TM_ROW1 -1 0 0 *TM_ROW2 0 0 1 *TM_ROW3 1 2 3 *TM_SCALE 1 1 1 }
  *MESH { *MESH_NUMVERTEX 4 *MESH_NUMFACES 2
    *MESH_VERTEX_LIST { *MESH_VERTEX 0 0 0 0 *MESH_VERTEX 1 1 0 0 *MESH_VERTEX 2 0 1 0 *MESH_VERTEX 3 0 0 1 }
    *MESH_FACE_LIST { *MESH_FACE 0: A: 0 B: 1 C: 2 AB: 1 BC: 1 CA: 0 *MESH_SMOOTHING 1,2 *MESH_MTLID 5
                      *MESH_FACE 1: A: 1 B: 0 C: 3 *MESH_SMOOTHING *MESH_MTLID 1 }
    *MESH_NUMTVERTEX 3 *MESH_TVERTLIST { *MESH_TVERT 0 0 0 0 *MESH_TVERT 1 1 0 0 *MESH_TVERT 2 0 1 0 }
    *MESH_NUMTVFACES 2 *MESH_TFACELIST { *MESH_TFACE 0 0 1 2 *MESH_TFACE 1 2 1 0 }
    *MESH_NORMALS { *MESH_FACENORMAL 0 0 0 1 *MESH_VERTEXNORMAL 0 0 0 1 *MESH_VERTEXNORMAL 1 0 0 1 *MESH_VERTEXNORMAL 2 0 0 1
                    *MESH_FACENORMAL 1 0 1 0 *MESH_VERTEXNORMAL 1 0 1 0 *MESH_VERTEXNORMAL 0 0 1 0 *MESH_VERTEXNORMAL 3 0 1 0 }
  }
  *TM_ANIMATION { *NODE_NAME "box" *CONTROL_POS_TRACK { *CONTROL_POS_SAMPLE 0 1 2 3 *CONTROL_POS_SAMPLE 160 2 2 3 }
                  *CONTROL_SCALE_TCB { *CONTROL_TCB_SCALE_KEY 0 1 1 1 0 0 0 0 0 0 0 0 0 *CONTROL_TCB_SCALE_KEY 320 2 2 2 0 0 0 0 0 0 0 0 0 } }
  *MATERIAL_REF 1
}
*LIGHTOBJECT { *NODE_NAME "o" *LIGHT_TYPE Omni *NODE_TM { *TM_ROW3 0 0 5 } *LIGHT_SETTINGS { *LIGHT_COLOR 1 1 1 *LIGHT_INTENS 1 } }
*CAMERAOBJECT { *NODE_NAME "c" *NODE_TM { *TM_ROW0 1 0 0 *TM_ROW1 0 1 0 *TM_ROW2 0 0 1 *TM_ROW3 0 0 10 } *CAMERA_SETTINGS { *CAMERA_FOV 0.8 } }
"#;

/// Bytes that change the structure when inserted or substituted.
const SPECIAL: &[&[u8]] =
    &[b"{", b"}", b"*", b"\"", b" ", b"\n", b"9", b"-", b"nan", b"99999999", b":", b",", b"*MESH_FACE", b"\xff\xfe"];

#[derive(Clone, Debug)]
enum Edit {
    Replace(usize, u8),
    Delete(usize, usize),
    Insert(usize, usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Replace(i, b)),
        (any::<usize>(), 1usize..20).prop_map(|(i, n)| Edit::Delete(i, n)),
        (any::<usize>(), 0..SPECIAL.len()).prop_map(|(i, s)| Edit::Insert(i, s)),
    ]
}

fn check(bytes: &[u8]) {
    match ase::parse_bytes(bytes, Path::new("fuzz.ase")) {
        Ok(scene) => {
            for m in &scene.meshes {
                for t in &m.triangles {
                    assert!(t.v.iter().all(|&v| (v as usize) < m.positions.len()));
                    assert!((t.material as usize) < scene.materials.len());
                }
            }
            let _ = ase::summary(&scene).to_string();
        }
        Err(e) => assert!(e.to_string().starts_with("fuzz.ase:"), "{e}"),
    }
}

#[test]
fn the_unmutated_fuzz_seed_is_a_valid_scene() {
    let s = ase::parse_str(VALID, Path::new("seed.ase")).expect("seed parses");
    assert_eq!((s.meshes.len(), s.lights.len(), s.materials.len()), (1, 1, 3));
    assert!(s.cameras.len() == 1 && s.meshes[0].motion.is_some());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn random_mutations_never_panic(edits in proptest::collection::vec(edit(), 1..8)) {
        let mut bytes = VALID.as_bytes().to_vec();
        for e in edits {
            let n = bytes.len().max(1);
            match e {
                Edit::Replace(i, b) => { if !bytes.is_empty() { bytes[i % n] = b; } }
                Edit::Delete(i, k) => { let i = i % n; let j = (i + k).min(bytes.len()); if i < j { bytes.drain(i..j); } }
                Edit::Insert(i, s) => { let i = i % (bytes.len() + 1); bytes.splice(i..i, SPECIAL[s].iter().copied()); }
            }
        }
        check(&bytes);
    }

    #[test]
    fn truncations_never_panic(cut in 0usize..VALID.len()) {
        check(&VALID.as_bytes()[..cut]);
    }
}
