# A Ray cluster for es, started with Ray's cluster launcher:
#   ray up cluster/aws.yaml          # from the repository root, with AWS credentials set
#   ray attach cluster/aws.yaml      # a shell on the head node
#   ray down cluster/aws.yaml
# Read docs/cluster.md first: Ray has no authentication, so these nodes belong on a private
# network, reached through SSH only. tests/test_cluster.py checks what it can of this file.
cluster_name: es

max_workers: 80             # the paper's 80 machines of 18 cores: 1,440 rollout workers
upscaling_speed: 1.0
idle_timeout_minutes: 10

provider:
  type: aws
  region: us-west-2
  cache_stopped_nodes: false
  # security_group: leave it to the launcher (it opens SSH to the launching machine and the
  # nodes to each other, nothing else), or name one of yours that does no more than that

auth:
  ssh_user: ubuntu

available_node_types:
  head:
    # the master: the update and the scheduler run here, and only here is the run directory
    node_config:
      InstanceType: c5.4xlarge
      ImageId: ami-0c2d06d50ce30b442   # Ubuntu 22.04; use a current one for your region
    resources: {CPU: 0}             # no rollouts on the head: it keeps the master's core free
  worker:
    # rollout workers: one Ray actor per CPU, with workers.aggregate = true one aggregator each
    node_config:
      InstanceType: c5.9xlarge        # 18 physical cores (36 vCPUs, hyper-threads)
      ImageId: ami-0c2d06d50ce30b442
    resources: {CPU: 18}            # one actor per physical core
    min_workers: 0
    max_workers: 80

head_node_type: head

# the same code on every node: es installed with the ray extra, at the commit you run
file_mounts:
  /home/ubuntu/es: .                 # this checkout
setup_commands:
  - sudo apt-get update && sudo apt-get install -y python3-venv
  - python3 -m venv /home/ubuntu/venv
  - /home/ubuntu/venv/bin/pip install -e '/home/ubuntu/es[ray]' -c /home/ubuntu/es/constraints.txt

head_start_ray_commands:
  - /home/ubuntu/venv/bin/ray stop
  - /home/ubuntu/venv/bin/ray start --head --port=6379 --include-dashboard=false --autoscaling-config=~/ray_bootstrap_config.yaml
worker_start_ray_commands:
  - /home/ubuntu/venv/bin/ray stop
  - /home/ubuntu/venv/bin/ray start --address=$RAY_HEAD_IP:6379

# Then, on the head node (ray attach), results written to /home/ubuntu/es/results:
#   cd ~/es && nohup ~/venv/bin/es train jobs/humanoid.toml --backend ray --address auto \
#       --set workers.aggregate=true > humanoid.log 2>&1 &
#   ~/venv/bin/es status results
