"""gym-morph: joint optimization of robot design and control (Schaff et al., ICRA 2019)."""

from setuptools import find_packages, setup

setup(
    name="gym-morph",
    version="0.2.0",
    description=(
        "Design-parameterized MuJoCo locomotion envs (Hopper, Walker, Ant) and joint "
        "design-control optimization"
    ),
    long_description=open("README.md", encoding="utf-8").read(),
    long_description_content_type="text/markdown",
    license="MIT",
    python_requires=">=3.11",
    packages=find_packages(
        include=["gym_morph", "gym_morph.*", "codesign", "codesign.*", "baselines", "baselines.*"]
    ),
    package_data={
        "gym_morph": ["assets/*.xml"],
        # The universal policies (codesign/policies): a trimmed run directory per env.
        "codesign": ["policies/*/config.json", "policies/*/checkpoint/*"],
    },
    install_requires=[
        "gymnasium[mujoco]>=1.4,<2",
        "mujoco>=4.0,<5",
        "numpy>=1.26",
        "imageio>=2.30",
        "imageio-ffmpeg>=0.4",
        "tqdm>=4.60",
        "stable-baselines3>=2.9,<3",
        "sb3-contrib>=2.9,<3",
        "tensorboard>=2.10",
        "scikit-optimize>=0.10.2",
        "scipy>=1.10",
        "matplotlib>=3.7",
    ],
    entry_points={
        "console_scripts": ["codesign = codesign.cli:main", "baselines = baselines.cli:main"]
    },
    extras_require={
        "ray": ["ray[default]>=2.9"],
        # SBX: SB3's off-policy algorithms in JAX (algo sbx_sac, sbx_tqc, sbx_crossq). It pins
        # jax below 0.12 (jax 0.10 on Python 3.11).
        "sbx": ["sbx-rl>=0.28"],
        # MuJoCo Warp: the batched vector envs' engine="warp" (every body on a GPU, or on
        # Warp's CPU device for tests).
        "warp": ["mujoco-warp>=4.0"],
        # The tests run a real local Ray instance, the SBX learners and the Warp engine (on the
        # CPU device), so the test extra includes all three; pytest-xdist runs them on every core.
        "dev": [
            "pytest>=8",
            "pytest-xdist>=3.5",
            # the tests' made_once fixture: a training fixture made once across xdist's workers
            "filelock>=3.12",
            "nbmake>=1.5",
            "ray[default]>=2.9",
            "sbx-rl>=0.28",
            "mujoco-warp>=4.0",
            "ruff>=0.6",
        ],
    },
)
