use bevy::prelude::*;
use bevy_pca_body::prelude::*;

fn main() {
    App::new()
        .add_plugins((DefaultPlugins, BodyModelPlugin::default()))
        .add_systems(Startup, setup)
        .run();
}

fn setup(
    mut commands: Commands,
    assets: Res<AssetServer>,
    mut materials: ResMut<Assets<StandardMaterial>>,
) {
    // The model shipped inside the crate; your own `.pcabody` files load from `assets/` as usual.
    let model = assets.load(DEFAULT_MODEL);
    let skin = MeshMaterial3d(materials.add(Color::srgb(0.8, 0.62, 0.52)));
    // Coefficients are in standard deviations (like SMPL's betas); the rest are zero.
    let body = BodyShape::new(model.clone(), vec![1.5, -1.0, 0.5]);
    commands.spawn((body, skin.clone()));
    // A reproducible random body within ±3 σ.
    let random = BodyShape::sample(model.clone(), 42, 20, Some(3.0)).expect("a valid clip");
    commands.spawn((random, skin.clone(), Transform::from_xyz(1.0, 0.0, 0.0)));
    // "1.80 m, 75 kg", solved once the body is built (its model has loaded).
    commands
        .spawn((
            BodyShape::mean(model),
            skin,
            Transform::from_xyz(-1.0, 0.0, 0.0),
        ))
        .observe(make_tall);
    let eye = Transform::from_xyz(0.0, 1.1, 4.6).looking_at(Vec3::new(0.0, 0.9, 0.0), Vec3::Y);
    commands.spawn((Camera3d::default(), eye));
    let sun = Transform::from_xyz(2.0, 4.0, 3.0).looking_at(Vec3::ZERO, Vec3::Y);
    commands.spawn((DirectionalLight::default(), sun));
}

fn make_tall(
    built: On<BodyBuilt>,
    models: Res<Assets<BodyModel>>,
    mut shapes: Query<&mut BodyShape>,
) {
    let Ok(mut shape) = shapes.get_mut(built.entity) else {
        return;
    };
    let Some(model) = models.get(&shape.model) else {
        return;
    };
    let targets = [
        Target::new(Measurement::Stature, 1.80),
        Target::new(Measurement::Mass, 75.0),
    ];
    if let Err(e) = shape.apply_targets(model, &targets, &TargetOptions::default()) {
        warn!("{e}"); // e.g. "stature = 2.6 m is out of reach: … within ±6 σ has 2.18 m"
    }
}
