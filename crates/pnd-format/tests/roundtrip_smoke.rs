use pnd_format::*;

fn tiny() -> (Metadata, Vec<Element>, Vec<Node>) {
    let e = Element::curved([0.25, 0.5], [0.1, -0.2], [1.0, 0.0, 0.0, 2.0], [0.2, 0.2], 0.05, 0.5);
    let e2 = Element::curved([0.75, 0.5], [0.0, 0.1], [0.0; 4], [0.2, 0.2], 0.05, 0.5);
    let n = Node { u_min: [0.0, 0.0], u_max: [1.0, 1.0], s_min: [-1.0, -1.0], s_max: [1.0, 1.0], first: 0, count: 2 };
    let meta = Metadata {
        source: SourceInfo { name: "t.png".into(), hash: 7, width: 2, height: 1 },
        step: 1.0,
        sigma_r: 0.05,
        sigma_h: 0.4247,
        green: GreenAxis::Up,
        wrap: WrapMode::Repeat,
        builder: BuilderInfo { name: "test".into(), version: "0".into(), params: vec![] },
        levels: vec![LevelInfo {
            level: 0,
            spacing: 1.0,
            grid: [2, 1],
            elements: IndexRange { first: 0, count: 2 },
            nodes: IndexRange { first: 0, count: 1 },
            depth: 1,
            lobes_max: 1,
            error_p50: 0.0,
            error_p95: 0.0,
        }],
    };
    (meta, vec![e, e2], vec![n])
}

#[test]
fn write_then_open_returns_the_same_arrays_mapped_and_compressed() {
    let dir = tempfile::tempdir().unwrap();
    let (meta, el, nodes) = tiny();
    for zstd_level in [None, Some(3)] {
        let p = dir.path().join("t.pnd");
        write_mixture(&p, &meta, &el, &nodes, &WriteOptions { zstd_level }).unwrap();
        let m = Mixture::open(&p).unwrap();
        assert_eq!(m.metadata(), &meta);
        assert_eq!(m.elements(), &el[..]);
        assert_eq!(m.nodes(), &nodes[..]);
        assert_eq!(m.is_compressed(), zstd_level.is_some());
        assert!((m.elements()[0].weight() - 0.5).abs() < 1e-5);
    }
}
